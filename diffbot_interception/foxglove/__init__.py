"""Live view in Foxglove without a ROS install: a WebSocket bridge on the Foxglove SDK.

:mod:`.bridge` turns the graph's topics into Foxglove channels (raw CDR, ``ros2msg``
schemas), :mod:`.params` serves the nodes' parameters through their own parameter services,
:mod:`.cli` is the ``foxglove_live`` executable (``python -m diffbot_interception.foxglove``)
that ``bringup --foxglove`` starts beside the graph.
"""
