<!-- Hard case: a point light almost touching a surface. Light 0 hangs 1 mm above
     the ground beside a box and a ball (the cube map's near plane, a fraction of
     its far plane, is farther than the ground right below it); light 1 sits 1 mm
     from the box's side face. Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="50"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="4.5, 4.5, 5.5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="point" id="lamp_on_ground">
        <point name="position" value="0.3, 0.001, 0.2"/>
    </emitter>
    <emitter type="point" id="lamp_at_box">
        <point name="position" value="-0.499, 0.3, -1"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world">
            <scale value="0.5"/>
            <translate x="-1" y="0.5" z="-1"/>
        </transform>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="1.2" y="0.5" z="1"/>
        <float name="radius" value="0.5"/>
    </shape>
</scene>
