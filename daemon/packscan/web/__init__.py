"""The station's web interface: live view, results, statistics, faults, station, users
and audit trail, served by a process of its own beside the daemon.

* :mod:`.settings` — the ``[web]`` config section (composed into the appliance schema);
* :mod:`.bridge` — the daemon's side: starts the web process, feeds it without waiting;
* :mod:`.process` — the web process (aiohttp), also ``packscan web`` alone;
* :mod:`.app`, :mod:`.pages`, :mod:`.actions` — sessions, CSRF, pages and actions;
* :mod:`.users`, :mod:`.audit`, :mod:`.faultlog`, :mod:`.db` — users and sessions, the
  hash-chained audit trail, the fault log, their database;
* :mod:`.live`, :mod:`.render`, :mod:`.explain`, :mod:`.stats`, :mod:`.view` — the live
  hub, pictures, verdicts in words, statistics, the station's description.

See ``README.md`` beside this file.
"""
