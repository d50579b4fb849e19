<!-- Instancing: a "post" shapegroup (a box and a ball) placed by `instance`s, and a "row"
     shapegroup that itself instances the post (nested instancing: Mitsuba 3 refuses it when
     rendering; shadowcheck flattens every instance to triangles, each instance its own
     shape named after it). Written for shadowcheck (issue 15 corpus). -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="5, 5, 6.5" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="160"/>
            <integer name="height" value="120"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <transform name="to_world">
            <lookat origin="-2.5, 6, 3" target="0, 0, 0" up="0, 0, 1"/>
        </transform>
        <float name="cutoff_angle" value="40"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>

    <shape type="shapegroup" id="post">
        <shape type="cube">
            <transform name="to_world">
                <scale x="0.15" y="0.5" z="0.15"/>
                <translate y="0.5"/>
            </transform>
        </shape>
        <shape type="sphere">
            <point name="center" x="0" y="1.2" z="0"/>
            <float name="radius" value="0.25"/>
        </shape>
    </shape>

    <shape type="shapegroup" id="row">
        <shape type="instance" id="row_left">
            <ref id="post"/>
            <transform name="to_world">
                <translate x="-0.8"/>
            </transform>
        </shape>
        <shape type="instance" id="row_right">
            <ref id="post"/>
            <transform name="to_world">
                <scale value="0.7"/>
                <translate x="0.8"/>
            </transform>
        </shape>
    </shape>

    <shape type="instance" id="post_a">
        <ref id="post"/>
        <transform name="to_world">
            <rotate y="1" angle="30"/>
            <translate x="1.5" z="1"/>
        </transform>
    </shape>

    <shape type="instance" id="row_back">
        <ref id="row"/>
        <transform name="to_world">
            <rotate y="1" angle="-20"/>
            <translate z="-1.5"/>
        </transform>
    </shape>
</scene>
