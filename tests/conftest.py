import os

import pytest
import torch

torch.set_num_threads(1)
# The notebooks run with their exercises' reference solutions filled in (notebooks/solutions/), so every check
# passes; the kernels nbval starts inherit this.
os.environ.setdefault("TDCR_SOLUTIONS", "1")


@pytest.fixture
def quiet_params():
    """Robot parameters with the measurement noise, registration error and drift walk switched off."""
    from tdcr_lite.robot import RobotParams

    return RobotParams(position_noise_mm=0.0, orientation_noise_deg=0.0, registration_position_mm=0.0,
                       registration_rotation_deg=0.0, offset_walk_mm_per_sqrt_s=0.0)
