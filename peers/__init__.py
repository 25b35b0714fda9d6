"""Off-the-shelf learners run beside ours through the harness's Agent protocol (optional: ``pip install -e .[peers]``)."""
