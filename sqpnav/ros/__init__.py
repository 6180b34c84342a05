"""ROS 2 interoperability: MCAP recordings with ROS 2 messages (optional extra ``ros``).

- :mod:`sqpnav.ros.definitions`: the shipped ROS 2 ``.msg`` definitions and
  the ``ros2msg`` schema text;
- :mod:`sqpnav.ros.cdr`: CDR encoders of the recorded message types;
- :mod:`sqpnav.ros.record`: :class:`RecordingPolicy`, :func:`write_recording`,
  :func:`record_episode`;
- :mod:`sqpnav.ros.read`: :func:`read_recording` → :class:`Recording`;
- :mod:`sqpnav.ros.replay`: :func:`replay_recording` (drive a planner from a recording).

Writing needs ``mcap``; reading also ``mcap-ros2-support`` (``pip install 'sqpnav[ros]'``).
See docs/ros2.md.
"""
