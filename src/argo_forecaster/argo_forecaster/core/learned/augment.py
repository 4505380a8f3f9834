"""More training agents from the same CSVs: every other fully observed, moving track.

A forecasting CSV holds 5 s of every tracked object; part of them (the AV and ``OTHERS``)
are observed at all 50 of the AGENT's timestamps. Used as focal agents (the original AGENT
becoming a neighbour), they roughly triple the training set of ``best``. Only the files of
the training split are read, so validation sequences stay unseen.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from argo_common.core.forecasting_csv import ForecastingCsvError, read_forecasting_csv
from argo_forecaster.core.data import sequence_from_table
from argo_forecaster.core.types import SEQ_LEN, Sequence
from argo_forecaster.errors import SequenceError


def extra_agent_sequences(
    files: Iterable[Path], min_travel_m: float = 3.0, progress: bool = False
) -> list[Sequence]:
    """Sequences centred on each non-AGENT track observed at all SEQ_LEN of the AGENT's
    timestamps and travelling at least ``min_travel_m`` (unreadable files are skipped)."""
    out: list[Sequence] = []
    it: Iterable[Path] = files
    if progress:
        from tqdm import tqdm

        it = tqdm(list(files), desc="extra agents", unit="csv")
    for path in it:
        try:
            table = read_forecasting_csv(path)
            agent_id = table.track_id_of("AGENT")
        except ForecastingCsvError:
            continue
        agent_ts, _ = table.track(agent_id)
        if agent_ts.shape[0] != SEQ_LEN:
            continue
        ids, counts = np.unique(table.track_ids, return_counts=True)
        for tid in ids[counts == SEQ_LEN]:
            if tid == agent_id:
                continue
            ts, xy = table.track(str(tid))
            if not np.array_equal(ts, agent_ts) or np.linalg.norm(xy[-1] - xy[0]) < min_travel_m:
                continue
            types = table.object_types.copy()
            types[table.object_types == "AGENT"] = "OTHERS"
            types[table.track_ids == tid] = "AGENT"
            try:
                seq = sequence_from_table(dataclasses.replace(table, object_types=types))
            except SequenceError:
                continue
            seq.scene.seq_id = f"{table.seq_id}:{tid}"
            out.append(seq)
    return out
