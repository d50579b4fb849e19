<!-- Ambient-occlusion test scene for shadowcheck (written for the project).
     Everything SSAO gets wrong in one view: creases (floor/wall and wall/wall
     corners), contacts (boxes resting on the floor and against the wall, a sphere
     touching the floor in one point), depth discontinuities (box and sphere
     silhouettes in front of the floor and the wall) and a ledge with a gap behind
     it (a thin shelf 0.15 units in front of the back wall: screen space cannot see
     the gap). Units: metres; use an AO radius of about 0.5. No lights: AO only. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="55"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="30"/>
        <transform name="to_world">
            <lookat origin="2.3, 2.2, 3.9" target="-0.7, 0.45, -1.1" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="160"/>
            <integer name="height" value="120"/>
        </film>
    </sensor>

    <!-- floor: y = 0, x and z in [-3, 3] -->
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>

    <!-- back wall: z = -2, x in [-3, 3], y in [0, 3] -->
    <shape type="rectangle" id="back_wall">
        <transform name="to_world">
            <scale x="3" y="1.5" z="1"/>
            <translate x="0" y="1.5" z="-2"/>
        </transform>
    </shape>

    <!-- left wall: x = -2.5, z in [-2, 3], y in [0, 3]; corner with the back wall -->
    <shape type="rectangle" id="left_wall">
        <transform name="to_world">
            <scale x="2.5" y="1.5" z="1"/>
            <rotate y="1" angle="90"/>
            <translate x="-2.5" y="1.5" z="0.5"/>
        </transform>
    </shape>

    <!-- a 0.8 box resting on the floor, turned 30 degrees -->
    <shape type="cube" id="box">
        <transform name="to_world">
            <scale value="0.4"/>
            <rotate y="1" angle="30"/>
            <translate x="-1.3" y="0.4" z="-0.4"/>
        </transform>
    </shape>

    <!-- a low box in contact with the floor and the back wall -->
    <shape type="cube" id="wall_box">
        <transform name="to_world">
            <scale x="0.5" y="0.3" z="0.3"/>
            <translate x="0.9" y="0.3" z="-1.7"/>
        </transform>
    </shape>

    <!-- a sphere touching the floor at (0.7, 0, 0.7) -->
    <shape type="sphere" id="ball">
        <point name="center" x="0.7" y="0.45" z="0.7"/>
        <float name="radius" value="0.45"/>
    </shape>

    <!-- a ledge (shelf) at y = 0.9 with a 0.15 gap between it and the back wall -->
    <shape type="cube" id="ledge">
        <transform name="to_world">
            <scale x="0.8" y="0.05" z="0.3"/>
            <translate x="-0.5" y="0.9" z="-1.55"/>
        </transform>
    </shape>

    <!-- a thin post under the far end of the ledge: a second crease against the wall -->
    <shape type="cube" id="post">
        <transform name="to_world">
            <scale x="0.08" y="0.425" z="0.08"/>
            <translate x="-1.2" y="0.425" z="-1.5"/>
        </transform>
    </shape>
</scene>
