% Reference output of MSS blendermann94.m (unmodified) over a grid of relative wind angles, for the
% coefficient sets of the loaded cargo vessel (2), the loaded container ship (4) and the loaded tanker (15).
% Run with the MSS function on the path given by MSS_FUNCS:
%   MSS_FUNCS=/path/to/them OUT=/path/to/out octave --no-gui -q make_wind_refs.m
addpath(getenv('MSS_FUNCS')); out_dir = getenv('OUT');
gamma_r = deg2rad((-180:2.5:180)');
V_r = 15.0;
% vessel_no, AFw (m^2), ALw (m^2), sH (m), sL (m), Loa (m): inputs only, not the project's ship areas
cases = [2, 500.0, 2100.0, 9.0, 4.0, 171.8;
         4, 650.0, 3400.0, 12.0, -6.0, 187.0;
         15, 1100.0, 3900.0, 14.0, -20.0, 325.0];
for c = 1:rows(cases)
  n = cases(c, 1);
  [tau_w, CX, CY, CK, CN] = blendermann94(gamma_r, V_r, cases(c, 2), cases(c, 3), cases(c, 4), cases(c, 5), cases(c, 6), n);
  f = fopen(fullfile(out_dir, sprintf('blendermann94_vessel%d.csv', n)), 'w');
  fprintf(f, 'gamma_r_rad,CX,CY,CK,CN,tau_X_N,tau_Y_N,tau_N_Nm\n');
  fprintf(f, '%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n', [gamma_r, CX, CY, CK, CN, tau_w']');
  fclose(f);
  f = fopen(fullfile(out_dir, sprintf('blendermann94_vessel%d_inputs.txt', n)), 'w');
  fprintf(f, 'vessel_no %d\nV_r %.17g\nAFw %.17g\nALw %.17g\nsH %.17g\nsL %.17g\nLoa %.17g\n', n, V_r, cases(c, 2:6));
  fclose(f);
end
disp(version());
