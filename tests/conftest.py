import pytest
import torch

torch.set_num_threads(1)


@pytest.fixture
def quiet_params():
    """Robot parameters with the measurement noise, registration error and drift walk switched off."""
    from tdcr_lite.robot import RobotParams

    return RobotParams(position_noise_mm=0.0, orientation_noise_deg=0.0, registration_position_mm=0.0,
                       registration_rotation_deg=0.0, offset_walk_mm_per_sqrt_s=0.0)
