# The keys `dp-hev vehicle import fastsim` reads, with their values, from NREL FASTSim's vehicle file
# fastsim-core/resources/vehicles/2016_TOYOTA_Prius_Two.yaml (https://github.com/NREL/fastsim, BSD-3-Clause,
# (c) Alliance for Sustainable Energy, LLC); the file's controller and state blocks are left out.
---
name: 2016 Toyota Prius Two FWD
year: 2016
pt_type:
  HEV:
    res:
      pwr_out_max_watts: 1000000.0
      energy_capacity_joules: 2700000.0
      eff_interp:
        Constant: 0.9848857801796105
      min_soc: 0.25
      max_soc: 0.95
    fc:
      pwr_out_max_watts: 71000.0
      eff_interp_from_pwr_out:
        data:
          grid:
            - v: 1
              dim: [12]
              data: [0.0, 0.005, 0.015, 0.04, 0.06, 0.1, 0.14, 0.2, 0.4, 0.6, 0.8, 1.0]
          values:
            v: 1
            dim: [12]
            data: [0.08, 0.1, 0.26, 0.33, 0.355, 0.37, 0.38, 0.38, 0.35, 0.34, 0.33, 0.32]
        strategy: Linear
        extrapolate: Error
      pwr_idle_fuel_watts: 0.0
    em:
      pwr_out_max_watts: 53000.0
      eff_interp_achieved:
        data:
          grid:
            - v: 1
              dim: [11]
              data: [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0]
          values:
            v: 1
            dim: [11]
            data: [0.85, 0.85, 0.87, 0.89, 0.9, 0.91, 0.93, 0.94, 0.94, 0.93, 0.92]
        strategy: Linear
        extrapolate: Error
    transmission:
      eff_interp: 0.98
chassis:
  drag_coef: 0.306
  frontal_area_square_meters: 2.22
  wheel_rr_coef: 0.0064
  num_wheels: 4
  wheel_radius_meters: 0.3175
  wheel_base_meters: 2.7
mass_kilograms: 1635.0
pwr_aux_base_watts: 1050.0
