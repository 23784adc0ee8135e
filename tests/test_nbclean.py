from elsa_hitl.nbclean import clean_notebook


def test_strips_timestamps_and_progress_bars_only():
    nb = {
        "metadata": {
            "papermill": {
                "start_time": "2026-01-01",
                "end_time": "x",
                "duration": 1.0,
                "parameters": {"a": 1},
            }
        },
        "cells": [
            {
                "cell_type": "code",
                "metadata": {
                    "execution": {"iopub.status.busy": "t"},
                    "papermill": {"duration": 2.0, "status": "completed"},
                    "tags": ["parameters"],
                },
                "outputs": [
                    {
                        "output_type": "stream",
                        "name": "stderr",
                        "text": "simulating: 40%|####  | 2/5 [00:01<00:01, 2.0it/s]\r",
                    },
                    {
                        "output_type": "stream",
                        "name": "stderr",
                        "text": "UserWarning: speed far from reference",
                    },
                    {
                        "output_type": "stream",
                        "name": "stdout",
                        "text": "100%| not a bar on stdout",
                    },
                    {"output_type": "stream", "name": "stderr", "text": "\n"},
                ],
            },
            {
                "cell_type": "code",
                "id": "5f1c0e2a",
                "metadata": {"tags": ["injected-parameters"]},
                "outputs": [],
            },
        ],
    }
    out = clean_notebook(nb)
    assert out["metadata"]["papermill"] == {"parameters": {"a": 1}}
    cell = out["cells"][0]
    assert cell["metadata"] == {"tags": ["parameters"]}
    assert [o["text"] for o in cell["outputs"]] == [
        "UserWarning: speed far from reference",
        "100%| not a bar on stdout",
    ]
    assert out["cells"][1]["id"] == "injected-parameters"
    assert out["cells"][1]["metadata"]["tags"] == ["injected-parameters", "hide-input"]


def test_drops_dask_log_records_with_their_tracebacks_only():
    """A worker's heartbeat racing the cluster's shutdown (the text of a real run): the record
    and its chained traceback go, a warning before it and a line after it stay; a stream of
    nothing but the record is dropped whole."""
    record = (
        "2026-12-15 17:00:04,372 - distributed.worker - ERROR - Failed to communicate with"
        " scheduler during heartbeat.\n"
        "Traceback (most recent call last):\n"
        '  File "/x/distributed/comm/tcp.py", line 226, in read\n'
        "    frames_nosplit_nbytes_bin = await stream.read_bytes(fmt_size)\n"
        "tornado.iostream.StreamClosedError: Stream is closed\n"
        "\n"
        "The above exception was the direct cause of the following exception:\n"
        "\n"
        "Traceback (most recent call last):\n"
        '  File "/x/distributed/worker.py", line 1165, in heartbeat\n'
        "distributed.comm.core.CommClosedError: in <TCP (closed) ConnectionPool.heartbeat_worker"
        " local=tcp://127.0.0.1:33638 remote=tcp://127.0.0.1:40215>: Stream is closed\n"
    )
    shutdown = "2026-12-15 17:00:05,001 - distributed.nanny - WARNING - Restarting worker\n"
    mixed = "UserWarning: speed far from reference\n" + record + shutdown + "done: 60 episodes\n"
    nb = {
        "metadata": {},
        "cells": [
            {
                "cell_type": "code",
                "metadata": {},
                "outputs": [
                    {"output_type": "stream", "name": "stderr", "text": mixed},
                    {"output_type": "stream", "name": "stderr", "text": [record]},
                    {"output_type": "stream", "name": "stdout", "text": record},
                ],
            }
        ],
    }
    outputs = clean_notebook(nb)["cells"][0]["outputs"]
    assert [(o["name"], o["text"]) for o in outputs] == [
        ("stderr", "UserWarning: speed far from reference\ndone: 60 episodes\n"),
        ("stdout", record),  # only stderr carries the workers' logs
    ]
