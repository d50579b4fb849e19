<!-- Hard case: light direction parallel and anti-parallel to the view direction
     (LiSPSM's degenerate case: the warp has no preferred axis). Light 0 travels
     exactly along the camera's forward axis (shadows hide behind their casters),
     light 1 exactly against it (almost everything the camera sees faces away; the
     underside of the canopy at the top of the image is lit), spot light 2 sits in
     the eye and looks where the camera looks (a headlight: no visible shadow).
     Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="60"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 3, 8" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="directional" id="parallel">
        <vector name="direction" value="0, -2.4, -8"/>
    </emitter>
    <emitter type="directional" id="anti_parallel">
        <vector name="direction" value="0, 2.4, 8"/>
    </emitter>
    <emitter type="spot" id="headlight">
        <float name="cutoff_angle" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 3, 8" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="6"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world">
            <scale value="0.5"/>
            <rotate y="1" angle="20"/>
            <translate x="-1.2" y="0.5" z="-0.5"/>
        </transform>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="1.2" y="0.7" z="0.3"/>
        <float name="radius" value="0.7"/>
    </shape>
    <shape type="rectangle" id="canopy">
        <transform name="to_world">
            <scale x="4" y="3" z="1"/>
            <rotate x="1" angle="90"/>
            <translate x="0" y="3.4" z="-2"/>
        </transform>
    </shape>
</scene>
