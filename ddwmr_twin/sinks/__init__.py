"""Where results go to be seen: Rerun recordings and live streams (``rerun/``) and PNG
figures (``plots/``). The only place that imports rerun or matplotlib.

May import: everything below (``sim``, ``studies``, ``plants`` for geometry). Never the CLI.
"""
