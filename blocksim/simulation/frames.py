"""A Result as a pandas DataFrame: the columns of traces.csv, indexed by t (pandas optional)."""

from __future__ import annotations


def to_pandas(result):
    """The traces as a DataFrame indexed by t, one column per signal component named as in
    traces.csv (`fk.mu[0]`); ImportError saying what to install when pandas is missing."""
    try:
        import pandas
    except ImportError:
        raise ImportError("result.to_pandas() needs pandas: "
                          "pip install 'blocksim[pandas]'") from None
    if result.batch:
        raise ValueError(f"to_pandas() takes the result of a single run, not of a sweep of "
                         f"{' x '.join(map(str, result.batch))} variants; index the traces "
                         "(result['fk.mu'][:, j]) or run one variant")
    names, table = result.table()
    return pandas.DataFrame(table[:, 1:], index=pandas.Index(table[:, 0], name="t"),
                            columns=names[1:])
