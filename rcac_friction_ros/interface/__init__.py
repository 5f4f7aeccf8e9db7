"""The message contract of a run, ROS-free (no rclpy): the topic table (:mod:`.topics`), the
layouts of the messages' contents (:mod:`.layouts`), the CDR bytes (:mod:`.cdr`) and the plant's
summary line (:mod:`.summary`). Nodes, recorder, reader, offline writer and benchmarks all take
them from here."""
