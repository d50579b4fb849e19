<!-- Hard case: extreme depth range. near_clip 0.01, far_clip 1e5; a 10 km ground
     with a small box 3.5 m from the eye, a sphere at 20 m, a tower at 1.5 km and
     a sphere at 4 km. Stresses the camera's depth buffer, cascade splits over
     seven decades, the orthographic fit of a huge frustum and a cube map whose
     near plane (a fraction of its far plane) clips nearby casters. Directional
     light 0, point light 1. Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="70"/>
        <float name="near_clip" value="0.01"/>
        <float name="far_clip" value="100000"/>
        <transform name="to_world">
            <lookat origin="0, 1.7, 0" target="0, 0, -12" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="directional" id="sun">
        <vector name="direction" value="0.5, -1, 0.3"/>
    </emitter>
    <emitter type="point" id="lamp">
        <point name="position" value="3, 6, -5"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="5000"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>
    <shape type="cube" id="near_box">
        <transform name="to_world">
            <scale value="0.15"/>
            <translate x="0.4" y="0.15" z="-3.5"/>
        </transform>
    </shape>
    <shape type="sphere" id="ball_20m">
        <point name="center" x="2" y="1" z="-20"/>
        <float name="radius" value="1"/>
    </shape>
    <shape type="cube" id="tower_1500m">
        <transform name="to_world">
            <scale x="20" y="50" z="20"/>
            <translate x="-30" y="50" z="-1500"/>
        </transform>
    </shape>
    <shape type="sphere" id="ball_4km">
        <point name="center" x="200" y="30" z="-4000"/>
        <float name="radius" value="30"/>
    </shape>
</scene>
