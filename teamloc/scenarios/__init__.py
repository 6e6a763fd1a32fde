"""Example scenarios shipped with teamloc (TOML files), addressable by name.

``teamloc.sim.load_scenario("pillars")`` reads ``pillars.toml`` from here.
"""
