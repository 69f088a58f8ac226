import numpy as np
import pytest

from afford_sim.errors import SimulationError
from afford_sim.geometry.primitives import box_mesh
from afford_sim.validation import _coacd_runner
from afford_sim.validation._coacd_runner import run_coacd_isolated


def test_isolated_decomposition_of_a_box() -> None:
    box = box_mesh([0.0, 0.0, 0.0], [0.1, 0.2, 0.3])
    pieces = run_coacd_isolated(box.vertices, box.faces, {"threshold": 0.05, "seed": 0})
    allv = np.concatenate(pieces)
    assert np.allclose(allv.min(axis=0), [0, 0, 0], atol=2e-3)
    assert np.allclose(allv.max(axis=0), [0.1, 0.2, 0.3], atol=2e-3)


def test_every_attempt_crashing_is_a_simulation_error(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def crash(vertices: np.ndarray, faces: np.ndarray, kwargs: dict) -> None:
        calls.append(kwargs)
        return None

    monkeypatch.setattr(_coacd_runner, "_attempt", crash)
    box = box_mesh([0.0, 0.0, 0.0], [0.1, 0.1, 0.1])
    with pytest.raises(SimulationError, match="crashed on every attempt"):
        run_coacd_isolated(box.vertices, box.faces, {"threshold": 0.05}, label="box")
    assert [c.get("preprocess_mode") for c in calls] == [None, "off", None]


@pytest.mark.slow
def test_the_hat_that_aborts_coacd_is_decomposed() -> None:
    from afford_sim.scenes import build_object
    from afford_sim.validation import ValidationConfig
    from afford_sim.validation.rigid_body import _COACD_SETTINGS

    hat = build_object("hat")
    kwargs = {"threshold": ValidationConfig().decomposition_threshold, "seed": 0, **_COACD_SETTINGS}
    pieces = run_coacd_isolated(hat.vertices, hat.faces, kwargs, label="hat")
    assert len(pieces) > 3
