"""ECL-Sim: procedural PyBullet households with ALFRED's objects, tasks and metrics.

Importing the package registers the Gymnasium environment ``ECLSim/Household-v0``.
"""

import gymnasium as _gym

__version__ = "0.1.0"

if "ECLSim/Household-v0" not in _gym.registry:
    _gym.register(id="ECLSim/Household-v0", entry_point="ecl_sim.env:HouseholdEnv",
                  max_episode_steps=None)
