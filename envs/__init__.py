"""Gymnasium environments on the hillmj rigs (installed as ``hillmj.envs``)."""
