"""Rollout recordings: every episode as MCAP (Foxglove) and Rerun ``.rrd``, indexed.

* :mod:`~taec.recording.episode`: what an episode holds, and the wrapper capturing it;
* :mod:`~taec.recording.scene`: road geometry and the display frame (y up, not mirrored);
* :mod:`~taec.recording.mcap`, :mod:`~taec.recording.rerun`: the two writers;
* :mod:`~taec.recording.writer`, :mod:`~taec.recording.index`: atomic files and the index;
* :mod:`~taec.recording.session`: what a training run records, under which names;
* :mod:`~taec.recording.verify`: reading both formats back;
* :mod:`~taec.recording.cli`: ``taec-recordings list / open / verify``.
"""
