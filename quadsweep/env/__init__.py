"""Crazyflie 2.0 physics, disturbances, PIDs, queries, batch rollout and gymnasium env."""

from gymnasium.envs.registration import register

from quadsweep.env.params import MODEL_VERSION

# The id's version is the model's: a change of the physics is a new environment.
ENV_ID = f"quadsweep/CrazyflieAttitude-v{MODEL_VERSION}"

register(id=ENV_ID, entry_point="quadsweep.env.crazyflie_attitude:CrazyflieAttitudeEnv")
