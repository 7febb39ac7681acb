"""Crazyflie 2.0 physics, disturbances, PIDs, queries, batch rollout and gymnasium env."""

from gymnasium.envs.registration import register

ENV_ID = "quadsweep/CrazyflieAttitude-v0"

register(id=ENV_ID, entry_point="quadsweep.env.crazyflie_attitude:CrazyflieAttitudeEnv")
