"""The paper's experiments on the twin: ``twin reproduce NAME|all``.

One module per experiment (``table_models``, ``importance``, ``sensor_reduction``,
``sessions``, ``transfer``, ``hri``), each a ``run(ctx) -> Report``; :mod:`.context` holds
what they share (datasets, trained models, output writing), :mod:`.scale` the sizes,
:mod:`.users` the transfer users' scaled bodies, :mod:`.runner` and :mod:`.cli` the command.
"""
