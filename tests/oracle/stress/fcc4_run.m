% Oracle outputs of f_collisioncone4 for the stress inputs, thesis (fixK10 off) and corrected (on),
% with four re-runs perturbed by 1e-12 for the fragility rule. Called by stress.py.
addpath(getenv('ORACLE_DIR'), fileparts(mfilename('fullpath')));
cases = jsondecode(fileread(getenv('STRESS_INPUTS')));
names = {'eta_up','eta_dn','eta_up_dot','eta_dn_dot'};
fid = fopen(getenv('STRESS_OUTPUT'), 'w');
randn('seed', 13);

function o = fcc4_once(x0, rep, fix_k10)
  % One f_collisioncone4 call on the inputs X0, perturbed when REP > 1.
  x = x0;
  if rep > 1, x = x.*(1+1e-12*randn(size(x))) + 1e-12*randn(size(x)); end
  o = cell(1, 4);
  [o{:}] = f_collisioncone4(x(1), x(2), x(3), x(4), x(5), x(6), fix_k10);
end

for c = 1:numel(cases)
  if iscell(cases), a = cases{c}; else, a = cases(c); end
  x0 = [a.mu a.nu a.p a.mudot a.nudot a.pdot];
  rec = struct();
  modes = {'none', 'all'};
  for m = 1:2
    % The bounds (outputs 1, 2) modulo 2*pi.
    [out, frag, good] = stress_reruns(@(rep) fcc4_once(x0, rep, m == 2), names, [], [1 2]);
    if ~good, rec.(['err_' modes{m}]) = 1; continue; end
    rec.(['out_' modes{m}]) = out; rec.(['frag_' modes{m}]) = frag;
  end
  fprintf(fid, '%s\n', json_encode_oracle(rec));
end
fclose(fid);
