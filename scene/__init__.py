"""Blender data the add-on reads and writes, one job a file.

Gather, compute, write: views.py reads a glass set into plain values and calls
core/ for the cameras and texture coordinates; draw.py draws them (render/);
upload.py writes the results back. update.py runs that for every set for one
eye (eye.py); live.py, viewer.py and handlers.py keep it current; facetize.py
writes what the add-on owns onto glass and clears it again.
"""
