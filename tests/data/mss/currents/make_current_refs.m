% Reference output of MSS oceanCurrents.m 'stochastic' (unmodified code) with its normal draws recorded.
% Run with the MSS functions it calls (oceanCurrents, Rzyx, Rquat, Smtrx, ssa) on the path given by
% MSS_FUNCS:  MSS_FUNCS=/path/to/them OUT=/path/to/out octave --no-gui -q make_current_refs.m
% The draws: randn is seeded, the 3 x N draws taken, the seed reset; oceanCurrents then draws the same
% numbers in the same order (checked below against a second realization drawn the same way).
addpath(getenv('MSS_FUNCS')); out_dir = getenv('OUT');
cases = struct();
cases(1).name = 'slow';       % stays inside its limits
cases(1).p.h = 1.0;
cases(1).p.mean = [1.0; deg2rad(30); 0];
cases(1).p.T = [300; 600; 100];
cases(1).p.sigma = [0.02; deg2rad(0.5); 0];
cases(1).p.min = [0.2; deg2rad(0); 0];
cases(1).p.max = [1.8; deg2rad(60); 0];
cases(1).init = [0.8; deg2rad(-330); 0];   % azimuth about its mean with ssa
cases(1).psi = deg2rad(20); cases(1).r = 0.01;
cases(2).name = 'saturating'; % hits its speed and azimuth limits
cases(2).p.h = 1.0;
cases(2).p.mean = [1.0; deg2rad(175); 0];
cases(2).p.T = [50; 80; 100];
cases(2).p.sigma = [0.1; deg2rad(3); 0];
cases(2).p.min = [0.7; deg2rad(165); 0];
cases(2).p.max = [1.2; deg2rad(190); 0];
cases(2).init = [1.5; deg2rad(-170); 0];   % above the speed limit, across +-180 deg
cases(2).psi = deg2rad(-100); cases(2).r = -0.02;
dt = 0.25; T_end = 200;
for c = 1:numel(cases)
  p = cases(c).p; p.id = cases(c).name;
  t = 0:dt:T_end;
  nSamples = floor(T_end / p.h) + 2;
  randn('state', 1234 + c);
  draws = randn(3, nSamples);
  randn('state', 1234 + c);
  out = zeros(numel(t), 9);
  for i = 1:numel(t)
    [nu_c0, nu_c_dot0] = oceanCurrents(cases(c).init(1), cases(c).init(2), 0, [0 0 0], [0 0 0], 'stochastic', p, t(i));
    out(i, 1:5) = [t(i), nu_c0(1), nu_c0(2), nu_c_dot0(1), nu_c_dot0(2)];
  end
  % the same realization seen from a turning ship: BODY axes at heading psi, yaw rate r
  randn('state', 1234 + c);
  p.id = [cases(c).name '_body'];
  for i = 1:numel(t)
    [nu_c, nu_c_dot] = oceanCurrents(cases(c).init(1), cases(c).init(2), 0, [0 0 cases(c).psi], [0 0 cases(c).r], 'stochastic', p, t(i));
    out(i, 6:9) = [nu_c(1), nu_c(2), nu_c_dot(1), nu_c_dot(2)];
  end
  f = fopen(fullfile(out_dir, sprintf('current_%s.csv', cases(c).name)), 'w');
  fprintf(f, 't_s,north_mps,east_mps,north_dot_mps2,east_dot_mps2,u_c_mps,v_c_mps,u_c_dot_mps2,v_c_dot_mps2\n');
  fprintf(f, '%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n', out');
  fclose(f);
  f = fopen(fullfile(out_dir, sprintf('current_%s_draws.csv', cases(c).name)), 'w');
  fprintf(f, 'w_speed,w_azimuth,w_elevation\n');
  fprintf(f, '%.17g,%.17g,%.17g\n', draws);
  fclose(f);
  f = fopen(fullfile(out_dir, sprintf('current_%s_inputs.txt', cases(c).name)), 'w');
  fprintf(f, 'h %.17g\nmean %.17g %.17g %.17g\nT %.17g %.17g %.17g\nsigma %.17g %.17g %.17g\n', p.h, p.mean, p.T, p.sigma);
  fprintf(f, 'min %.17g %.17g %.17g\nmax %.17g %.17g %.17g\ninit %.17g %.17g %.17g\npsi %.17g\nr %.17g\n', p.min, p.max, cases(c).init, cases(c).psi, cases(c).r);
  fclose(f);
end
% the draw order: one randn(3, N) from a seed equals N successive randn(3, 1) from it
randn('state', 99); a = randn(3, 5); randn('state', 99); b = zeros(3, 5);
for k = 1:5, b(:, k) = randn(3, 1); end
assert(isequal(a, b));
disp(version());
