from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from argo_common.core.forecasting_csv import ForecastingCsvError, read_forecasting_csv


def test_real_sample_sequence(argoverse_data: Path) -> None:
    table = read_forecasting_csv(argoverse_data / "av1/forecasting/sample/2645.csv")
    assert table.city_name == "MIA"
    ts, xy = table.track(table.track_id_of("AGENT"))
    assert ts.shape == (50,) and xy.shape == (50, 2)
    assert np.all(np.diff(ts) > 0)
    av_ts, _ = table.track(table.track_id_of("AV"))
    assert av_ts.shape == (50,)
    assert table.seq_id == "2645"


def test_bad_files_are_named(tmp_path: Path) -> None:
    bad = tmp_path / "7.csv"
    bad.write_text("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n1.0,a,AGENT,nan,2.0,PIT\n")
    with pytest.raises(ForecastingCsvError, match=r"7\.csv.*NaN"):
        read_forecasting_csv(bad)
    trunc = tmp_path / "8.csv"
    trunc.write_text("TIMESTAMP,TRACK_ID\n")
    with pytest.raises(ForecastingCsvError, match=r"8\.csv"):
        read_forecasting_csv(trunc)
