"""Simulator standing in for motion capture and TurtleBot3 bases (see ``sim_node``)."""
