"""compare.py targets for the corrected mode: the thesis adapters with ``corrected=True``."""

from functools import partial

from swarm_ca.core.thesis import MultUasAA, cc_pn_aa, f_collisioncone4

f_collisioncone4_corrected = partial(f_collisioncone4, corrected=True)
cc_pn_aa_corrected = partial(cc_pn_aa, corrected=True)
MultUasAA_corrected = partial(MultUasAA, corrected=True)
