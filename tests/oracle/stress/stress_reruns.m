function [out, frag, good, msg] = stress_reruns(once, names, discrete, angles)
% [out, frag, good, msg] = stress_reruns(once, names, discrete, angles)
% The oracle's fragility rule for one call: ONCE(rep) runs it (rep 1 as given, 2..5 perturbed)
% and returns its outputs as a cell array. GOOD is false, with MSG saying why, at the first run
% that fails or returns a complex or non-finite output (the rest are not run); otherwise OUT
% holds the first run's outputs under NAMES and FRAG says whether a perturbed run moved
% (stress_moved with DISCRETE and ANGLES).
out = struct(); frag = false; good = true; msg = '';
res = cell(5, numel(names));
for rep = 1:5
  try
    o = once(rep);
  catch err
    good = false; msg = err.message; return;
  end
  o = o(1:numel(names));
  for q = 1:numel(o)
    if ~isreal(o{q}) || any(~isfinite(o{q}(:))), good = false; msg = 'nonfinite'; return; end
  end
  res(rep, :) = o;
end
for rep = 2:5, frag = frag || stress_moved(res(1, :), res(rep, :), discrete, angles); end
for q = 1:numel(names), out.(names{q}) = res{1, q}; end
end
