% Oracle outputs of mult_uas_aa (cleared state) for the stress inputs, thesis and corrected,
% with four re-runs perturbed by 1e-12 for the fragility rule, and complex_risk. Called by stress.py.
addpath(getenv('ORACLE_DIR'), fileparts(mfilename('fullpath')));
cases = jsondecode(fileread(getenv('STRESS_INPUTS')));
names = {'alphadotc','gammadotc','vdotc','pdcKOUT','tcKOUT','vcKOUT','r','rh','rv','rdot','conflict','cflct_array','cflct_arrayv'};
disc = [11 12 13];
fid = fopen(getenv('STRESS_OUTPUT'), 'w');
randn('seed', 11);

function o = mult_once(in, rep)
  % One mult_uas_aa call from a cleared state on the inputs IN, perturbed when REP > 1.
  args = stress_mult_args(in, rep > 1);
  clear mult_uas_aa
  o = cell(1, 14);
  [o{:}] = mult_uas_aa(args{:});
end

for c = 1:numel(cases)
  if iscell(cases), a = cases{c}; else, a = cases(c); end
  in = a.inputs; hasnc = isfield(in, 'noncoop');
  rec = struct();
  if hasnc
    rec.risky = complex_risk(in.Rl, in.VO, in.x_ALL, in.y_ALL, in.z_ALL, in.noncoop.x, in.noncoop.y, in.noncoop.z);
  else
    rec.risky = complex_risk(in.Rl, in.VO, in.x_ALL, in.y_ALL, in.z_ALL);
  end
  modes = {'none', 'all'};
  for m = 1:2
    ccaa_fixes(modes{m});
    [out, frag, good, msg] = stress_reruns(@(rep) mult_once(in, rep), names, disc, []);
    if ~good
      rec.(['err_' modes{m}]) = msg; continue;
    end
    rec.(['out_' modes{m}]) = out; rec.(['frag_' modes{m}]) = frag;
  end
  fprintf(fid, '%s\n', json_encode_oracle(rec));
end
fclose(fid);
