"""The results base: save() writes what tables(), summary() and figures() hold, readable back."""

import csv
import json
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from downhole_dynamics.results import Results, write_table


class _Sine(Results):
    def __init__(self):
        self.t = np.linspace(0.0, 1.0, 11)

    def tables(self):
        return {"signal": {"t_s": self.t, "y_m": np.sin(self.t)}}

    def summary(self):
        return {"peak_m": np.float64(np.sin(1.0)), "undefined": math.inf, "modes": np.array([1, 2])}

    def figures(self):
        fig, ax = plt.subplots()
        ax.plot(self.t, np.sin(self.t))
        return {"signal": fig}


def test_save_round_trips_tables_summary_and_figures(tmp_path):
    written = _Sine().save(tmp_path)
    assert set(written) == {"signal.csv", "summary.json", "signal.png"}
    with open(tmp_path / "signal.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t_s", "y_m"]
    values = np.array(rows[1:], float)
    np.testing.assert_array_equal(values[:, 1], np.sin(np.linspace(0.0, 1.0, 11)))   # repr precision
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary == {"peak_m": math.sin(1.0), "undefined": "inf", "modes": [1, 2]}
    assert (tmp_path / "signal.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unequal_columns_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unequal length"):
        write_table(tmp_path / "x.csv", {"a": [1, 2], "b": [1]})


def test_campbell_and_modal_results_save_through_the_base(tmp_path):
    """The rotordynamics results are Results too: save() writes their tables, a summary and the
    figure, and the CSV gives back the frequencies to the 10 significant digits it keeps."""
    from downhole_dynamics.analysis.campbell import campbell
    from downhole_dynamics.analysis.modal import modal_analysis
    from downhole_dynamics.bha import BHA, GroundSpring, Section
    from downhole_dynamics.fem import assemble

    section = Section(length=1.2, od=0.06, id=0.0, youngs_modulus=210e9, density=7850, elements=8, poisson_ratio=0.3)
    springs = tuple(GroundSpring(node=n, dof="lateral", stiffness=5e6, damping=50.0) for n in (1, 9))
    bha = BHA(sections=(section,), springs=springs)
    result = campbell(bha, rpm=np.linspace(0.0, 3000.0, 4), n_modes=4, excitations=(1,), supports="free",
                      axial_preload=False, max_element_length=0.15, progress=False)
    written = result.save(tmp_path / "campbell")
    assert {"campbell.csv", "critical_speeds.csv", "summary.json", "campbell.png"} <= set(written)
    with open(written["campbell.csv"]) as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == result.rpm.size * result.n_modes
    frequencies = np.array([float(r["frequency_hz"]) for r in rows]).reshape(result.frequency_hz.shape)
    np.testing.assert_allclose(frequencies, result.frequency_hz, rtol=1e-9)
    assert json.loads(written["summary.json"].read_text())["n_modes"] == 4
    modal = modal_analysis(assemble(bha, axial_preload=False, supports="free"), 100.0, 4)
    written = modal.save(tmp_path / "modal")
    assert {"modes.csv", "summary.json", "mode_shapes.png"} <= set(written)
    with open(written["modes.csv"]) as handle:
        saved = [float(r["frequency_hz"]) for r in csv.DictReader(handle)]
    np.testing.assert_allclose(saved, modal.frequency_hz, rtol=1e-15)
