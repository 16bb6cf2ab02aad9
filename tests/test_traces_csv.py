"""traces.csv: the bytes numpy's savetxt wrote (`%.17g`), each number read back as the same
float, whatever the number of rows against the rows formatted at a time."""

import csv
import io

import numpy as np
import pytest

from blocksim.simulation import traces

AWKWARD = [0.0, -0.0, 0.1, -1 / 3, 1e-300, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
           -1e22, 123456789012345678.0, np.pi, np.nan, np.inf, -np.inf, 1e16, 1e17, 9.5e-5]


def savetxt_bytes(names, table) -> str:
    """traces.csv as it was written before: the csv module's header, then numpy's savetxt."""
    handle = io.StringIO(newline="")
    csv.writer(handle).writerow(names)
    np.savetxt(handle, table, fmt="%.17g", delimiter=",")
    return handle.getvalue()


def written(names, table) -> str:
    handle = io.StringIO(newline="")
    traces.write_csv(handle, names, lambda rows: table[rows], len(table))
    return handle.getvalue()


@pytest.mark.parametrize("count", [0, 1, 7, 10, 23])
def test_the_bytes_are_savetxt_s_across_chunks(monkeypatch, count):
    monkeypatch.setattr(traces, "CSV_ROWS", 10)
    rng = np.random.default_rng(count)
    values = np.concatenate([AWKWARD, rng.standard_normal(200) * 10.0 ** rng.integers(-30, 30, 200)])
    table = rng.choice(values, size=(count, 3))
    names = ["t", "a.out[0]", 'odd,"name"']
    assert written(names, table) == savetxt_bytes(names, table)


def test_every_number_reads_back_as_the_same_float():
    table = np.array(AWKWARD).reshape(-1, 1)
    rows = list(csv.reader(io.StringIO(written(["x"], table))))
    assert rows[0] == ["x"]
    back = np.array([float(row[0]) for row in rows[1:]])
    assert back.tobytes() == table[:, 0].tobytes()  # bit for bit: -0.0, nan and inf too


def test_a_run_s_traces_csv_is_its_table(tmp_path):
    import blocksim
    from conftest import LECTURE
    result = blocksim.load(LECTURE / "task_space_control.yaml").run(t_final=0.05)
    with open(result.save(tmp_path) / "traces.csv", newline="") as handle:
        assert handle.read() == savetxt_bytes(*result.table())
