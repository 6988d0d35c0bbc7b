% Call sequences of the ideal simulation (thesis mode) for the stress scenarios, replayed in
% corrected mode, and three perturbed replays per mode for the first fragile step (the oracle's
% rule for sequences). Truncated before the first complex_risk step. Called by stress.py.
addpath(getenv('ORACLE_DIR'), fileparts(mfilename('fullpath')));
scen = jsondecode(fileread(getenv('STRESS_INPUTS')));
fid = fopen(getenv('STRESS_OUTPUT'), 'w');
randn('seed', 17);
onames = {'alphadotc','gammadotc','vdotc','pdcKOUT','tcKOUT','vcKOUT','r','rh','rv','rdot','conflict','cflct_array','cflct_arrayv'};
for s = 1:numel(scen)
  if iscell(scen), a = scen{s}; else, a = scen(s); end
  ccaa_fixes('none');
  sc = make_scenario(a.name, [], 'rot', a.rot, 'dhdg', a.dhdg(:), 'dz', a.dz(:));
  if a.noncoop
    sc.noncoop = struct('V', a.nc_V, 'x', a.nc_x, 'y', a.nc_y, 'z', a.nc_z, 'beta', a.nc_beta, 'chi', 0);
  end
  res = ideal_sim(sc, struct('feed_rates', 'none', 'keep_calls', true));
  calls = res.calls;
  K = numel(calls);
  for k = 1:numel(calls)
    if calls{k}.complex_risk, K = k - 1; break; end
  end
  steps = cell(1, K);
  for k = 1:K, steps{k} = struct('inputs', calls{k}.inputs, 'outputs', calls{k}.outputs, 'state_after', calls{k}.state_after); end
  modes = {'none', 'all'}; ffs = [-1 -1];
  for m = 1:2
    ccaa_fixes(modes{m});
    for rep = 0:3
      clear mult_uas_aa
      for k = 1:K
        args = stress_mult_args(steps{k}.inputs, rep > 0);
        o = cell(1, 14);
        try
          [o{:}] = mult_uas_aa(args{:});
        catch
          if ffs(m) < 0 || k - 1 < ffs(m), ffs(m) = k - 1; end
          break;
        end
        out = struct(); for q = 1:13, out.(onames{q}) = o{q}; end
        if rep == 0
          if m == 2
            steps{k}.outputs_corrected = out; steps{k}.state_after_corrected = o{14};
          end
          ref{k} = o(1:13);
        else
          if stress_moved(ref{k}, o(1:13), 11:13, [])
            if ffs(m) < 0 || k - 1 < ffs(m), ffs(m) = k - 1; end
            break;
          end
        end
      end
    end
  end
  rec = struct('name', a.label, 'feed_rates', 'none', 'dt', 0.1, 'nuas', numel(sc.x), ...
    'fragile', ffs(1) >= 0, 'first_fragile_step', ffs(1), ...
    'fragile_corrected', ffs(2) >= 0, 'first_fragile_step_corrected', ffs(2), ...
    'truncated_at_complex_risk_step', K, 'steps', {steps});
  fprintf(fid, '%s\n', json_encode_oracle(rec));
end
fclose(fid);
