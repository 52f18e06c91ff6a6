"""Independent reference implementations (scipy ports of the thesis codes, closed-form
beams, event-driven re-implementations) that the tests check the framework against and
the benchmarks use as baselines. Not part of the installed package: nothing in
``downhole_dynamics`` imports them; they run from a checkout (the repository root on
``sys.path``, as pytest and ``bench/`` set it)."""
