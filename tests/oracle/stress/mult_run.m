% Oracle outputs of mult_uas_aa (cleared state) for the stress inputs, thesis and corrected,
% with four re-runs perturbed by 1e-12 for the fragility rule, and complex_risk. Called by stress.py.
addpath(getenv('ORACLE_DIR'), fileparts(mfilename('fullpath')));
cases = jsondecode(fileread(getenv('STRESS_INPUTS')));
names = {'alphadotc','gammadotc','vdotc','pdcKOUT','tcKOUT','vcKOUT','r','rh','rv','rdot','conflict','cflct_array','cflct_arrayv'};
cont = {'V_ALL','x_ALL','y_ALL','z_ALL','alpha_ALL','gamma_ALL','vdot_ALL','alphadot_ALL','gammadot_ALL'};
ncn = {'V','x','y','z','beta','chi','vdot','betadot','chidot'};
disc = [11 12 13];
fid = fopen(getenv('STRESS_OUTPUT'), 'w');
randn('seed', 11);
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
    res = cell(5, 13); good = true; msg = '';
    for rep = 1:5
      b = in;
      if rep > 1
        b = stress_perturb(b, cont);
        if hasnc, b.noncoop = stress_perturb(b.noncoop, ncn); end
      end
      args = {b.Rl,b.VO,b.DMAX,b.dt,b.V_ALL(:),b.x_ALL(:),b.y_ALL(:),b.z_ALL(:),b.alpha_ALL(:),b.gamma_ALL(:),b.vdot_ALL(:),b.alphadot_ALL(:),b.gammadot_ALL(:)};
      if hasnc, for q = 1:numel(ncn), args{end+1} = b.noncoop.(ncn{q})(:); end, end
      try
        clear mult_uas_aa
        o = cell(1, 14);
        [o{:}] = mult_uas_aa(args{:});
        for q = 1:13, if ~isreal(o{q}) || any(~isfinite(o{q}(:))), good = false; msg = 'nonfinite'; end, end
        res(rep, :) = o(1:13);
      catch err
        good = false; msg = err.message;
      end
      if ~good, break; end
    end
    if ~good
      rec.(['err_' modes{m}]) = msg; continue;
    end
    frag = false;
    for rep = 2:5, frag = frag || stress_moved(res(1, :), res(rep, :), disc, []); end
    out = struct(); for q = 1:13, out.(names{q}) = res{1, q}; end
    rec.(['out_' modes{m}]) = out; rec.(['frag_' modes{m}]) = frag;
  end
  fprintf(fid, '%s\n', json_encode_oracle(rec));
end
fclose(fid);
