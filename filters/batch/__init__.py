"""A folder of scans rigged on dask.distributed: `run.run_batch` (local cluster or a scheduler), `scan` (one scan in a child process), `resume` (skip what is done), `progress` (tqdm), `cluster`."""
