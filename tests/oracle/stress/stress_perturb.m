function s = stress_perturb(s, names)
% s = stress_perturb(s, names)
% The oracle's fragility perturbation of the fields NAMES of struct S:
% x -> x.*(1+1e-12*randn) + 1e-12*randn, elementwise, in the order given.
for q = 1:numel(names)
  v = s.(names{q});
  s.(names{q}) = v.*(1+1e-12*randn(size(v))) + 1e-12*randn(size(v));
end
end
