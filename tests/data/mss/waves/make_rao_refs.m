% Reference output of MSS's waveMotionRAO.m (unmodified) and the vessel RAO tables it reads.
%
% Run from a checkout of MSS (https://github.com/cybergalactic/MSS) under GNU Octave:
%   octave-cli --eval "addpath('LIBRARY/environment'); cd('<this folder>'); make_rao_refs('<MSS root>')"
% Writes, for the S175 container ship (HYDRO/vessels_shipx/s175/s175.mat) and the WAMIT tanker
% (HYDRO/vessels_wamit/tanker/tanker.mat):
%   <name>_rao.txt        main particulars, headings, the zero-speed motion RAOs (surge, sway, yaw:
%                         amplitude and phase, frequency x heading) and the zero-speed mean drift
%                         coefficients (surge, sway, yaw), one table per line, columns first
%   <name>_wf_inputs.txt  a JONSWAP sea (Hs 4 m, w0 0.6 rad/s, gamma 3.3, 60 frequencies) from
%                         waveDirectionalSpectrum.m without spreading: its Omega, S and Amp, and the
%                         random phases waveMotionRAO draws at its first call (rng(12345, 'twister'))
%   <name>_wf_motion.csv  waveMotionRAO's eta_WF, nu_WF (surge, sway, yaw) and wave elevation at
%                         t, U, psi and wave directions beta_wave (beta_wave - psi: 0 following sea)
function make_rao_refs(mss)
  cases = {'HYDRO/vessels_shipx/s175/s175.mat', 's175'; 'HYDRO/vessels_wamit/tanker/tanker.mat', 'tanker'};
  for c = 1:2
    clear waveMotionRAO;
    load(fullfile(mss, cases{c, 1}), 'vessel');
    write_tables(vessel, [cases{c, 2} '_rao.txt']);
    maxFreq = 3.0;  % as MSS's exWaveMotionRAO.m: the tables cut at 3 rad/s
    if vessel.motionRAO.w(end) > maxFreq
      w_index = find(vessel.motionRAO.w > maxFreq, 1) - 1;
      vessel.motionRAO.w = vessel.motionRAO.w(1:w_index);
      for DOF = 1:length(vessel.motionRAO.amp)
        vessel.motionRAO.amp{DOF} = vessel.motionRAO.amp{DOF}(1:w_index, :, :);
        vessel.motionRAO.phase{DOF} = vessel.motionRAO.phase{DOF}(1:w_index, :, :);
      end
    end
    omegaMax = vessel.motionRAO.w(end);
    N = 60; Hs = 4; w0 = 0.6; gam = 3.3;
    rand('twister', 7);
    [S_M, Omega, Amp] = waveDirectionalSpectrum('JONSWAP', [Hs, w0, gam], N, omegaMax, false);
    rng(12345, 'twister'); phases = 2 * pi * rand(N, 1);  % waveMotionRAO's draws at its first call
    f = fopen([cases{c, 2} '_wf_inputs.txt'], 'w');
    fprintf(f, 'params %.17g %.17g %.17g %.17g %.17g %.17g\n', Hs, w0, gam, N, omegaMax, vessel.main.g);
    row(f, 'Omega', Omega); row(f, 'S', S_M); row(f, 'Amp', Amp); row(f, 'phases', phases);
    fclose(f);
    f = fopen([cases{c, 2} '_wf_motion.csv'], 'w');
    fprintf(f, 't,U,psi,beta_wave,surge,sway,yaw,u,v,r,elevation\n');
    for t = [0, 7.3, 55.5, 123.4]
      for U = [0, 5]
        for beta_rel_deg = [0, 25, 90, 135, 180, 200, 270, 345]
          psi = 0.3; beta_wave = psi + deg2rad(beta_rel_deg);
          [eta, nu, ~, elev] = waveMotionRAO(t, S_M, Amp, Omega, 0, vessel, U, psi, beta_wave, N);
          fprintf(f, '%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n', ...
                  t, U, psi, beta_wave, eta(1), eta(2), eta(6), nu(1), nu(2), nu(6), elev);
        end
      end
    end
    fclose(f);
  end
end

function write_tables(vessel, out)
  % the drift tables are amp{1} (surge), amp{2} (sway) and amp{3} (yaw) in both files
  f = fopen(out, 'w');
  m = vessel.main;
  fprintf(f, 'main %.17g %.17g %.17g %.17g %.17g\n', m.Lpp, m.B, m.T, m.g, m.rho);
  row(f, 'headings', vessel.headings); row(f, 'motion_w', vessel.motionRAO.w); row(f, 'drift_w', vessel.driftfrc.w);
  names = {'surge', 'sway', 'yaw'}; motion = [1 2 6]; drift = [1 2 3];
  for i = 1:3
    row(f, ['motion_amp_' names{i}], vessel.motionRAO.amp{motion(i)}(:, :, 1));
    row(f, ['motion_phase_' names{i}], vessel.motionRAO.phase{motion(i)}(:, :, 1));
    row(f, ['drift_' names{i}], vessel.driftfrc.amp{drift(i)}(:, :, 1));
  end
  fclose(f);
end

function row(f, name, values)
  fprintf(f, '%s', name); fprintf(f, ' %.17g', values(:)); fprintf(f, '\n');
end
