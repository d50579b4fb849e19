<!-- <include> and <ref>: the material and the mesh live in common/parts.xml; the mesh file
     it names (meshes/tetra.obj) is found through the search path: run with `-a common`
     (Mitsuba's own convention; without it the mesh file is not found, one line).
     Written for shadowcheck (issue 15 corpus). -->
<scene version="3.0.0">
    <include filename="common/parts.xml"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="4, 3.5, 5" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="160"/>
            <integer name="height" value="120"/>
        </film>
    </sensor>

    <emitter type="point" id="bulb">
        <point name="position" x="-1.5" y="3.5" z="1.5"/>
        <rgb name="intensity" value="20"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="plastic"/>
    </shape>
</scene>
