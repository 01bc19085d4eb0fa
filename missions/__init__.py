"""The user's layer: mission files, the runner, logs, comparisons and the ``dngvf`` command line."""
