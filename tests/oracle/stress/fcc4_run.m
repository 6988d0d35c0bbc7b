% Oracle outputs of f_collisioncone4 for the stress inputs, thesis (fixK10 off) and corrected (on),
% with four re-runs perturbed by 1e-12 for the fragility rule. Called by stress.py.
addpath(getenv('ORACLE_DIR'), fileparts(mfilename('fullpath')));
cases = jsondecode(fileread(getenv('STRESS_INPUTS')));
names = {'eta_up','eta_dn','eta_up_dot','eta_dn_dot'};
fid = fopen(getenv('STRESS_OUTPUT'), 'w');
randn('seed', 13);
for c = 1:numel(cases)
  if iscell(cases), a = cases{c}; else, a = cases(c); end
  x0 = [a.mu a.nu a.p a.mudot a.nudot a.pdot];
  rec = struct();
  modes = {'none', 'all'};
  for m = 1:2
    res = cell(5, 4); good = true;
    for rep = 1:5
      x = x0;
      if rep > 1, x = x.*(1+1e-12*randn(size(x))) + 1e-12*randn(size(x)); end
      try
        o = cell(1, 4);
        [o{:}] = f_collisioncone4(x(1), x(2), x(3), x(4), x(5), x(6), m == 2);
        for q = 1:4, if ~isreal(o{q}) || any(~isfinite(o{q}(:))), good = false; end, end
        res(rep, :) = o;
      catch err
        good = false;
      end
      if ~good, break; end
    end
    if ~good, rec.(['err_' modes{m}]) = 1; continue; end
    frag = false;   % the bounds (outputs 1, 2) modulo 2*pi
    for rep = 2:5, frag = frag || stress_moved(res(1, :), res(rep, :), [], [1 2]); end
    out = struct(); for q = 1:4, out.(names{q}) = res{1, q}; end
    rec.(['out_' modes{m}]) = out; rec.(['frag_' modes{m}]) = frag;
  end
  fprintf(fid, '%s\n', json_encode_oracle(rec));
end
fclose(fid);
