% Reference output of MSS waveSpectrum.m (unmodified) for the spectra vessel_env.task.waves implements.
% Run with the MSS function on the path given by MSS_FUNCS:
%   MSS_FUNCS=/path/to/them OUT=/path/to/out octave --no-gui -q make_wave_refs.m
addpath(getenv('MSS_FUNCS')); out_dir = getenv('OUT');
W = (0:0.01:3)';  % rad/s; MSS replaces W(1) = 0 by 1e-4
cases = {
  'bretschneider', 1, [2.0, 1.5];
  'pierson_moskowitz', 2, [15.0];
  'ittc_T0', 3, [4.0, 10.0];
  'ittc_T1', 4, [4.0, 8.5];
  'ittc_Tz', 5, [4.0, 7.5];
  'jonswap_fetch', 6, [15.0, 100e3];
  'jonswap', 7, [4.0, 0.6, 3.3];
  'jonswap_dnv_gamma', 7, [4.0, 0.6, 0];
};
f = fopen(fullfile(out_dir, 'wave_spectra.csv'), 'w');
fprintf(f, 'w_rad_s');
for c = 1:rows(cases), fprintf(f, ',%s', cases{c, 1}); end
fprintf(f, '\n');
S = zeros(numel(W), rows(cases));
for c = 1:rows(cases)
  S(:, c) = waveSpectrum(cases{c, 2}, cases{c, 3}, W, 0);
end
fprintf(f, [repmat('%.17g,', 1, rows(cases)) '%.17g\n'], [W, S]');
fclose(f);
f = fopen(fullfile(out_dir, 'wave_spectra_inputs.txt'), 'w');
for c = 1:rows(cases)
  fprintf(f, '%s %d', cases{c, 1}, cases{c, 2}); fprintf(f, ' %.17g', cases{c, 3}); fprintf(f, '\n');
end
fclose(f);
disp(version());
