"""`--scheduler ADDRESS`: the same batch submitted to an existing Dask cluster (here one started
by the test) runs on that cluster's workers and gives the same tables as a local run."""

import os

import pandas as pd
from dask.distributed import Client, LocalCluster

from tennis_coach.cli import main
from tennis_coach.evaluation.store import ClipStore
from tennis_coach.evaluation.synthetic import LIBRARY_NAME, write_synthetic_class


def test_batch_on_an_existing_cluster(tmp_path, capsys):
    roster = write_synthetic_class(tmp_path / "class", n_students=2)
    library = str(roster.parent / LIBRARY_NAME)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        pids = set(client.run(os.getpid).values())
        assert main(["evaluate", str(roster), "-o", str(tmp_path / "remote"), "--scheduler",
                     cluster.scheduler_address, "--reference", library, "--quiet"]) == 0
    store = ClipStore(tmp_path / "remote")
    records = [store.get(key) for key in store.computed_keys()]
    assert len(records) == 3 and {r["worker_pid"] for r in records} == pids
    assert main(["evaluate", str(roster), "-o", str(tmp_path / "local"), "--workers", "1",
                 "--reference", library, "--quiet"]) == 0
    for name in ("table1_action_correction.csv", "table2_teaching_effect.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "remote" / name),
                                      pd.read_csv(tmp_path / "local" / name))
    assert capsys.readouterr().err == ""
