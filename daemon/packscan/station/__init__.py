"""The running station: everything between the PLC's trigger and the stored result.

:mod:`.build` makes a :class:`~.line.Line` from a config (real or simulated devices);
the line wires the :mod:`.cycle` (trigger → acquisition → measurement → verdict → PLC →
store) to the :mod:`.acquisition` (trigger board, projector, cameras; :mod:`.board`
keeps the board's link), the measurement pool (:mod:`.workers`), the PLC server, the
results store (:mod:`.recording` keeps captures), the reference-box self-check
(:mod:`.selfcheck`) and the watchdogs (:mod:`.supervision`); :mod:`.service` runs it as
a daemon (signals, sd_notify, logging).
"""
