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
