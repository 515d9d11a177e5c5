"""Fleets: several missions flown together, with the exact separation of every pair.

- `yaml_format`: the fleet file (YAML, top-level key `fleet:`): `load_fleet`, `is_fleet_file`
- `frame`: one local frame for all vehicles (the first vehicle's home)
- `schedule`: pairwise certificates (`trajectory.separation`) and the start schedule
- `compile`: `compile_fleet(spec) -> FleetPlan`
- `fleet_file`: the fleet plan file (`"format": "mavplan.fleet"`): `fleet_to_json`,
  `load_fleet_plan`
- `report`, `plot`: the compile report and the top-view PNG

Nothing is imported here, so `import mavplan.fleet.yaml_format` stays light (the CLI's file
kind check).
"""
