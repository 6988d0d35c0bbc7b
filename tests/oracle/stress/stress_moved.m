function moved = stress_moved(ref, got, discrete, angles)
% moved = stress_moved(ref, got, discrete, angles)
% The oracle's fragility test between two calls' outputs (cell arrays REF and GOT):
% a vector length changes, an output at an index in DISCRETE changes at all, or another
% moves by more than 1e-6*(1+|v|); outputs at an index in ANGLES are compared modulo 2*pi.
moved = false;
for q = 1:numel(ref)
  x = ref{q}; y = got{q};
  if numel(x) ~= numel(y), moved = true; return; end
  if any(discrete == q)
    if any(x(:) ~= y(:)), moved = true; return; end
  else
    d = abs(x(:) - y(:));
    if any(angles == q), d = min(d, abs(2*pi - d)); end
    if any(d > 1e-6*(1+abs(x(:)))), moved = true; return; end
  end
end
end
