"""Render-farm job descriptions as plain data (no bpy): the Open Job Description
bundle and the Flamenco job type. scene/farm.py writes them next to a copy of
the scene; every path in them is relative to the bundle or a job parameter, so
a bundle keeps working after it is moved to shared storage."""
