% Oracle outputs of cc_pn_aa for the stress inputs, thesis and corrected, with four re-runs
% perturbed by 1e-12 for the fragility rule, and complex_risk (thesis vectors leave those out;
% a latched violation never enters the cone loop). Called by stress.py.
addpath(getenv('ORACLE_DIR'), fileparts(mfilename('fullpath')));
cases = jsondecode(fileread(getenv('STRESS_INPUTS')));
names = {'psidotc','gamdotc','acc','violation','evasion','evasionv','flag','flagv','sensvol','conflict','cflct_int','cflct_intv'};
contn = {'x_O','y_O','z_O','V_O','vdot','psi0','gamma0','x_F','y_F','z_F','V_F','vfdot','psiF','gammaF','psidF','gammadF','Rl','VO'};
disc = [4 5 6 7 8 10 11 12];
fid = fopen(getenv('STRESS_OUTPUT'), 'w');
randn('seed', 7);

function o = ccpn_once(a, rep, contn)
  % One cc_pn_aa call on case A, its inputs CONTN perturbed when REP > 1.
  b = a;
  if rep > 1, b = stress_perturb(b, contn); end
  o = cell(1, 12);
  [o{:}] = cc_pn_aa(b.x_O,b.y_O,b.z_O,b.V_O,b.vdot,b.psi0,b.gamma0,b.x_F(:),b.y_F(:),b.z_F(:),b.V_F(:),b.vfdot(:),b.psiF(:),b.gammaF(:),b.psidF(:),b.gammadF(:),b.Rl,b.VO,b.Fv,b.Fe,b.Fev,b.Ff,b.Ffv,b.Fsv(:));
end

for c = 1:numel(cases)
  if iscell(cases), a = cases{c}; else, a = cases(c); end
  rec = struct();
  rec.risky = ~a.Fv && complex_risk(a.Rl, a.VO, a.x_O, a.y_O, a.z_O, a.x_F, a.y_F, a.z_F);
  modes = {'none', 'all'};
  for m = 1:2
    ccaa_fixes(modes{m});
    [out, frag, good] = stress_reruns(@(rep) ccpn_once(a, rep, contn), names, disc, []);
    if ~good
      rec.(['err_' modes{m}]) = 1;
      continue;
    end
    rec.(['out_' modes{m}]) = out;
    rec.(['frag_' modes{m}]) = frag;
  end
  fprintf(fid, '%s\n', json_encode_oracle(rec));
end
fclose(fid);
