<!-- Hard case: lights behind the camera. A directional light travelling roughly
     along the view direction (light 0), a spot light (1) and a point light (2)
     placed behind the eye, outside the scene bounds, looking past the camera at
     the scene. Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="55"/>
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

    <emitter type="directional" id="sun_behind">
        <vector name="direction" value="0.35, -1, -1.6"/>
    </emitter>
    <emitter type="spot" id="spot_behind">
        <float name="cutoff_angle" value="25"/>
        <transform name="to_world">
            <lookat origin="1.5, 5.5, 15" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </emitter>
    <emitter type="point" id="point_behind">
        <point name="position" value="-1, 4, 11"/>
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
    <shape type="cube" id="pillar">
        <transform name="to_world">
            <scale x="0.25" y="1.5" z="0.25"/>
            <translate x="0.2" y="1.5" z="-3"/>
        </transform>
    </shape>
</scene>
