"""The figure scripts: one per figure of the paper (``fig*.py``) and per study beyond it (``ext_*.py``), with the
shared look in ``style.py``.  An installed package carries them as ``replication.figures``; the build loads them by
path (:func:`replication.build.load_script`)."""
