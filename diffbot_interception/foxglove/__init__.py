"""Live view in Foxglove without a ROS install: a WebSocket bridge on the Foxglove SDK.

:mod:`.bridge` turns the graph's topics into Foxglove channels (raw CDR, ``ros2msg``
schemas), :mod:`.params` serves the nodes' parameters through their own parameter services,
:mod:`.cli` is the ``foxglove_live`` executable (``python -m diffbot_interception.foxglove``)
that ``bringup --foxglove`` starts beside the graph when it runs as processes.  A composed run
that records every topic feeds a bridge of its own from its recorder instead: :mod:`.tap` (in
the composed process) writes the recorded messages a client wants down a pipe to :mod:`.feed`
(the bridge process); :mod:`.inprocess` starts and stops the two.
"""
