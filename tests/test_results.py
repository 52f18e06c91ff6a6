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
