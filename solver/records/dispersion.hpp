// dispersion.hpp: Pochhammer-Chree dispersion of the first longitudinal mode of a round elastic bar
// (Bancroft 1941), and the dispersion-corrected propagation of a measured wave along the bar.
//
// The frequency equation (Pochhammer 1876, Chree 1889), in Bancroft's form divided by beta so that it
// holds on both sides of c = c_T:
//     (2/a)(beta^2 + k^2) [alpha J1(alpha a)] [J1(beta a)/beta] - (beta^2 - k^2)^2 J0(alpha a) [J1(beta a)/beta]
//       - 4 k^2 [alpha J1(alpha a)] J0(beta a) = 0,
//     alpha^2 = k^2 (c^2/c_L^2 - 1),  beta^2 = k^2 (c^2/c_T^2 - 1),
// with k = 2 pi / Lambda, a the radius, c_T^2 = c0^2 / (2 (1 + nu)), c_L^2 = c0^2 (1 - nu) / ((1 + nu)(1 - 2 nu))
// and c0 = sqrt(E / rho). Where alpha^2 or beta^2 < 0 the Bessel functions of imaginary argument are
// the modified ones (J0(i s) = I0(s), x J1(x) -> -s I1(s), J1(x)/x -> I1(s)/s), so every bracket
// stays real. The first mode's phase velocity is the largest root below c0: c -> c0 as a/Lambda -> 0
// (Rayleigh: c/c0 ~ 1 - nu^2 pi^2 (a/Lambda)^2) and -> the Rayleigh surface speed for short waves.
//
// Units: SI. Bessel functions: std::cyl_bessel_j / std::cyl_bessel_i (<cmath>, C++17).
#pragma once

#include <vector>

#include "solver/scenes/analysis.hpp"

namespace shpb::solver::records {

struct DispersionModel {
  double c0 = 0.0;  // bar wave speed sqrt(E / rho) (m/s)
  double poisson = 0.3;
  double radius = 0.0;  // (m)
};

// The left side of the frequency equation at phase velocity ratio c/c0 and a/Lambda (dimensionless).
double pochhammer_chree_residual(double c_ratio, double radius_over_wavelength, double poisson);

// c/c0 of the first longitudinal mode at a/Lambda (> 0; 1 at 0). Bisection to 1e-12.
double phase_velocity_ratio(double radius_over_wavelength, double poisson);

// The wave `s` as seen `distance_m` further along its direction of travel (a negative distance: as
// it was before): each Fourier component delayed by distance / c(f) with c(f) the first mode's phase
// velocity (FFT, zero-padded against wrap-around). Without dispersion this is shift(s, distance / c0).
Signal propagate_dispersive(const Signal& s, double distance_m, const DispersionModel& model);

}  // namespace shpb::solver::records
