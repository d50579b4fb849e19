<!-- A closed room (a box seen from inside: floor, ceiling and four walls) lit by a point
     light above the table: a table on four legs, a cabinet against a wall, a shelf, a ball
     and a torus on the floor. Every receiver is lit or shadowed by the cube map's six faces,
     and the walls and floor cross all the face boundaries (seams). Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="75"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.05"/>
        <float name="far_clip" value="20"/>
        <transform name="to_world">
            <lookat origin="2.6, 2.3, 2.2" target="-0.8, 0.7, -1.0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="512"/>
            <integer name="height" value="384"/>
        </film>
    </sensor>

    <emitter type="point" id="bulb">
        <point name="position" x="-0.9" y="2.0" z="-0.9"/>
        <rgb name="intensity" value="15"/>
    </emitter>

    <shape type="cube" id="room">
        <transform name="to_world">
            <scale x="3" y="1.5" z="2.5"/>
            <translate y="1.5"/>
        </transform>
    </shape>

    <shape type="cube" id="table_top">
        <transform name="to_world">
            <scale x="0.7" y="0.03" z="0.45"/>
            <translate x="-0.6" y="0.78" z="-0.5"/>
        </transform>
    </shape>
    <shape type="cube" id="leg0">
        <transform name="to_world"><scale x="0.04" y="0.375" z="0.04"/><translate x="-1.22" y="0.375" z="-0.87"/></transform>
    </shape>
    <shape type="cube" id="leg1">
        <transform name="to_world"><scale x="0.04" y="0.375" z="0.04"/><translate x="0.02" y="0.375" z="-0.87"/></transform>
    </shape>
    <shape type="cube" id="leg2">
        <transform name="to_world"><scale x="0.04" y="0.375" z="0.04"/><translate x="-1.22" y="0.375" z="-0.13"/></transform>
    </shape>
    <shape type="cube" id="leg3">
        <transform name="to_world"><scale x="0.04" y="0.375" z="0.04"/><translate x="0.02" y="0.375" z="-0.13"/></transform>
    </shape>

    <shape type="cube" id="cabinet">
        <transform name="to_world">
            <scale x="0.3" y="0.9" z="0.6"/>
            <translate x="-2.65" y="0.9" z="0.8"/>
        </transform>
    </shape>

    <shape type="cube" id="shelf">
        <transform name="to_world">
            <scale x="0.6" y="0.02" z="0.15"/>
            <translate x="0.9" y="1.9" z="-2.33"/>
        </transform>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="1.2" y="0.35" z="-1.2"/>
        <float name="radius" value="0.35"/>
    </shape>

    <shape type="ply" id="torus">
        <string name="filename" value="meshes/torus.ply"/>
        <transform name="to_world">
            <scale value="0.3"/>
            <translate x="-1.7" y="0.09" z="1.4"/>
        </transform>
    </shape>
</scene>
