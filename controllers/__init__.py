"""The paper's controller side (Liu et al. 2026): model, graph, observer, laws, delays, stability.

Pure numpy/scipy; nothing here imports JSBSim, ``aircraft`` or ``validation``.
"""
