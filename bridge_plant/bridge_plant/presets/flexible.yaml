# Bridge 2 of the thesis: the Sitka deck with its stiffness reduced (a less conservative design).
# Same data as Bridge 1 except the two mode-1 frequencies. Mode-1 data, SI units; each value
# {value, unit, source}; 'reconstructed:' marks a value the OCR lost, with the reason
# (bridge_plant/README.md, "The thesis's values and their reconstruction").
name: flexible
description: "Thesis Bridge 2 (Sitka deck, reduced stiffness), chapter VII"
parameters:
  mass_per_length_kgpm: {value: 6859.0, unit: kg/m, source: "thesis ch. VII (i): m = 6.859e3 kg/m (143.3 slugs/ft)"}
  inertia_per_length_kgm: {value: 124517.0, unit: kg m^2/m, source: "thesis ch. VII (i): I_s = 12.4517e4 kg m^2/m (2.8e4 slug ft^2/ft)"}
  span_m: {value: 137.16, unit: m, source: "thesis ch. VII (i): l = 137.16 m (450 ft)"}
  width_m: {value: 11.43, unit: m, source: "thesis ch. VII (i): B = 11.43 m"}
  stay_modulus_pa: {value: 1.586e+11, unit: Pa, source: "thesis ch. VII (i): E0 = 1.586e11 N/m^2 (23e6 psi)"}
  stay_area_m2: {value: 1.045e-2, unit: m^2, source: "thesis ch. VII (i): A0 = 1.045e-2 m^2 (16.2 in^2)"}
  stay_length_m: {value: 54.9486, unit: m, source: "reconstructed: pylon 30.48 m (100 ft) above the deck, a = l/3 = 45.72 m (public data on the John O'Connell / Sitka Harbor Bridge); l0 = hypot(30.48, 45.72)"}
  stay_angle_deg: {value: 33.6901, unit: deg, source: "reconstructed: same stay geometry, phi = atan(30.48/45.72)"}
  omega_g_radps: {value: 3.3653, unit: rad/s, source: "thesis ch. VII (ii): w_g = 3.3653 rad/s"}
  omega_f_radps: {value: 5.6863, unit: rad/s, source: "thesis ch. VII (ii): w_f = 5.6863 rad/s"}
  zeta_g: {value: 0.01, unit: "1", source: "reconstructed: a usual damping ratio for a steel stayed deck (J_g lost in the OCR)"}
  zeta_f: {value: 0.01, unit: "1", source: "reconstructed: a usual damping ratio for a steel stayed deck (J_f lost in the OCR)"}
  air_density_kgpm3: {value: 1.25, unit: kg/m^3, source: "thesis ch. VII (i): rho = 1.25 kg/m^3 (0.002425 slug/ft^3)"}
  deck_height_m: {value: 16.0, unit: m, source: "reconstructed: 52 ft navigation clearance (deck height Z* lost in the OCR)"}
  dead_load_tension_n: {value: 2.772e+6, unit: N, source: "reconstructed: T0 = m g l / (6 sin phi): each stay station carries a third of the span's deck weight, on two stays"}
  surface_drag_k: {value: 0.003, unit: "1", source: "thesis ch. VII (i): K = 0.003 (data of its Ref. 10)"}
  power_law_p: {value: 0.14285714285714285, unit: "1", source: "thesis ch. VII (i): p = 1/7"}
  static_lift_l0: {value: 0.0, unit: "1", source: "thesis ch. VII (i): L0 = 0.0"}
  static_moment_m0: {value: 0.05, unit: "1", source: "thesis ch. VII (i): M0 = 0.05"}
  lift_slope_dcl_dpsi: {value: 1.5, unit: 1/rad, source: "thesis ch. VII (i): dC_L/dpsi = 1.5"}
  moment_slope_dcm_dpsi: {value: 0.93, unit: 1/rad, source: "thesis ch. VII (i): dC_M/dpsi = 0.93"}
  angle_of_attack_psi_deg: {value: 0.0, unit: deg, source: "thesis ch. VII (i): psi = 0 deg"}
  coherence_k1: {value: 7.0, unit: "1", source: "thesis eq 84: K1 = 7"}
  reference_height_z1_m: {value: 10.0, unit: m, source: "thesis eq 92-93: Z1* = 10 m"}
  karman_k1: {value: 0.4751, unit: "1", source: "thesis eq 92: K1 = 0.4751 (= 4/sqrt(70.8), read as a von Karman spectrum, the printed equation being garbled)"}
  karman_k2: {value: 1.169e-2, unit: "1", source: "thesis eq 92: K2 = 1.169e-2"}
flutter_derivatives:
  file: flutter_derivatives.yaml
