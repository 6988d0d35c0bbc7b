function args = stress_mult_args(in, perturb)
% args = stress_mult_args(in, perturb)
% The arguments of mult_uas_aa for the inputs IN (a vector case's "inputs"), perturbed first by
% stress_perturb when PERTURB: the cooperative vectors, then the non-cooperative ones if any.
cont = {'V_ALL','x_ALL','y_ALL','z_ALL','alpha_ALL','gamma_ALL','vdot_ALL','alphadot_ALL','gammadot_ALL'};
ncn = {'V','x','y','z','beta','chi','vdot','betadot','chidot'};
hasnc = isfield(in, 'noncoop');
if perturb
  in = stress_perturb(in, cont);
  if hasnc, in.noncoop = stress_perturb(in.noncoop, ncn); end
end
args = {in.Rl,in.VO,in.DMAX,in.dt,in.V_ALL(:),in.x_ALL(:),in.y_ALL(:),in.z_ALL(:),in.alpha_ALL(:),in.gamma_ALL(:),in.vdot_ALL(:),in.alphadot_ALL(:),in.gammadot_ALL(:)};
if hasnc, for q = 1:numel(ncn), args{end+1} = in.noncoop.(ncn{q})(:); end, end
end
