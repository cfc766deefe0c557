"""Execute a notebook cell by cell (nbclient); fail, naming the cell, if one fails. It
runs in a temporary working folder, removed afterwards, so the files it writes go
nowhere else.

    python python/run_notebook.py examples/default_point.ipynb
"""
import sys
import tempfile

import nbclient
import nbformat

for path in sys.argv[1:]:
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory(prefix="panflow-notebook-") as work:
        client = nbclient.NotebookClient(
            nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": work}}
        )
        client.execute()
    ran = sum(1 for c in nb.cells if c.cell_type == "code")
    print(f"{path}: all {ran} code cells ran")
