"""core.render_request: the frames a Blender command line renders, as its -f and -a options say."""

from curved_glass_reflections.core.render_request import frames_of_list, requested_frames


def test_the_frame_lists_of_render_frame():
    assert frames_of_list("7", 1, 250) == [7]
    assert frames_of_list("2,8", 1, 250) == [2, 8]
    assert frames_of_list("3..6", 1, 250) == [3, 4, 5, 6]
    assert frames_of_list("+2,-1", 10, 250) == [12, 249]
    assert frames_of_list("+0..+2", 10, 250) == [10, 11, 12]


def test_stills_render_their_frames_and_anything_else_the_whole_range():
    blend = ["blender", "-b", "scene.blend"]
    assert requested_frames(blend + ["-f", "500"], 1, 1000) == [500]
    assert requested_frames(blend + ["-o", "/tmp/f_####", "--render-frame", "8,2", "-f", "2..3"], 1, 250) == [2, 3, 8]
    assert requested_frames(blend + ["-s", "1", "-e", "4", "-a"], 1, 250) is None
    assert requested_frames(blend + ["-f", "3", "--render-anim"], 1, 250) is None  # an animation too
    assert requested_frames(blend + ["--python", "x.py"], 1, 250) is None  # a script's render: not said
    assert requested_frames(blend + ["--", "-f", "5"], 1, 250) is None  # a script's own arguments
    assert requested_frames(blend + ["-f", "five"], 1, 250) is None
    assert requested_frames(blend + ["-f"], 1, 250) is None
